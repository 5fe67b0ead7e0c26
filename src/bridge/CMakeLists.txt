# clap_bridge: not built yet.
