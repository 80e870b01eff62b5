enabled: true
uri: null                  # null = sqlite:///<repo>/mlflow.db; $MLFLOW_TRACKING_URI wins over both
experiment_prefix: bakgrasp
