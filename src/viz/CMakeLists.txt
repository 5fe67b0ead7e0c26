# clap_viz: not built yet.
