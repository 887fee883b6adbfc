"""Every node's option table (pure data, no ROS import): what each node declares, its
defaults, ranges and meaning. The nodes declare them; the config parser and run_formation.sh
check ``-p`` and params files against them; docs/reference.md is generated from them."""
