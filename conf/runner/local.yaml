defaults: [runner_schema]
workers: 2
executor: process
