# runner.address=tcp://HOST:PORT connects to a running scheduler; null starts a local cluster.
defaults: [runner_schema]
executor: dask
# workers, address: the schema's defaults (lbexp/config/schema.py), written there only
