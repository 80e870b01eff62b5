gallery:
  per_category: 2
  max_objects: 26
