# clap_collect: not built yet.
