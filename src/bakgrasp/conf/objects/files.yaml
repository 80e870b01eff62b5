# A folder of meshes laid out <root>/<category>/**/<name>.{obj,off,stl,ply} (ModelNet40's layout).
# Per-face part labels: <name>.parts.txt beside the mesh (see docs/architecture.md).
defaults:
  - /objects_base@_here_
  - _self_
source: files
root: null               # objects.root=/path/to/ModelNet40
per_category: null       # null = every file
extensions: ["obj", "off", "stl", "ply"]   # quoted: YAML reads a bare off as false
scale: category          # category: rescale to the category's size range | source: keep file units
units: m                 # with scale=source: m | cm | mm
size_tolerance: 2.0
max_failed_fraction: 0.5   # real datasets hold bad files: each is listed under skipped in reports/ingest.json      # with scale=source: plausible = category range widened by this factor
category_map:            # folder name -> catalog category
  cup: mug
  glass: wine_glass
  wineglass: wine_glass
  bottles: bottle
  knives: knife
  pans: pan
  frying_pan: pan
  hammers: hammer
  screwdrivers: screwdriver
  spoons: spoon
  forks: fork
  pens: pen
  cans: can
