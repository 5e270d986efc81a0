# @package _global_
# The default: the base configs as they are, sized for a 2-core CPU (about 15 minutes).
