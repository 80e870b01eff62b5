# The embedded object library: parametric families with structural variants (bakgrasp.objects.generators).
defaults:
  - _base
  - _self_
source: procedural
scale: category          # size drawn from the category's real-world range (bakgrasp.catalog)
