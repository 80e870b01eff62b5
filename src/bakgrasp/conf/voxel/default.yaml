resolution: 50   # the paper's 50x50x50 binary grid
padding: 1       # empty cells kept around the object on each side
