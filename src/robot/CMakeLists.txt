# clap_robot: not built yet.
