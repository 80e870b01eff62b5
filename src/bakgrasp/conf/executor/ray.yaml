name: ray
address: null    # a running cluster (ray://host:10001 or host:6379); null: $RAY_ADDRESS, else a local Ray on 127.0.0.1
workers: null    # CPUs a local Ray may use (null = all cores); ignored when joining a cluster
