name: ray
address: null    # $RAY_ADDRESS wins; null and unset = start a local Ray
workers: null    # CPUs a local Ray may use (null = all cores); ignored when joining a cluster
