# clap_eval: not built yet.
