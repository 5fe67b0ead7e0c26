# clap_tasks: not built yet.
