# No dropout: R = I throughout (the baseline Lb-DNN).
defaults: [dropout_schema]
period: null
keep: null
until: null
