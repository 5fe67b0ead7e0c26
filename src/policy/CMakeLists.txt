# clap_policy: not built yet.
