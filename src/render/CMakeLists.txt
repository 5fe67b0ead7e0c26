# clap_render: not built yet.
