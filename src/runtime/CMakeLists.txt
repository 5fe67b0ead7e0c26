# clap_runtime: not built yet.
