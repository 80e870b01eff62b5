enabled: true
uri: null                  # null = sqlite:///<repo>/mlflow.db; $MLFLOW_TRACKING_URI wins over both
experiment_prefix: bakgrasp
register_model: bakgrasp-togcnn   # the train stage registers its model under this name (null: log, don't register)
best_metric: val_MAP       # a multirun's parent run records its best job by this child metric (if logged)
best_mode: max             # max | min
