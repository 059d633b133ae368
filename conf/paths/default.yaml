root_dir: ${oc.env:LOKI_EXP_ROOT,${hydra:runtime.cwd}}
cache_dir: ${oc.env:LOKI_EXP_CACHE,${paths.root_dir}/.cache}
ethucy_dir: ${oc.env:LOKI_EXP_ETHUCY,${paths.root_dir}/../shared/data/ethucy}
output_dir: ${hydra:runtime.output_dir}
