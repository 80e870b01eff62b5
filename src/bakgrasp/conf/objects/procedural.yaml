# The embedded object library: parametric families with structural variants (bakgrasp.objects.generators).
defaults:
  - /objects_base@_here_
  - _self_
source: procedural
scale: category          # size drawn from the category's real-world range (bakgrasp.catalog)
