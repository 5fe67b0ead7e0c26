# clap_data: not built yet.
