# clap_kinematics: not built yet.
