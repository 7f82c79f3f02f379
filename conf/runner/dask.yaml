# runner.address=tcp://HOST:PORT connects to a running scheduler; null starts a local cluster.
defaults: [runner_schema]
workers: 2
executor: dask
address: null
