# @package _global_
# The default preset is params.yaml as it stands (laptop scale).
{}
