# clap_sim: not built yet.
