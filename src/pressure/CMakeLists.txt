# clap_pressure: not built yet.
