# Everything a run writes goes under Hydra's run directory (outputs/... or multirun/...).
output_dir: ${hydra:runtime.output_dir}
# Fixed validation/test sets; null: $GGIK_DATA_DIR/cache, else data/cache of a source checkout,
# else ~/.cache/ggik.
cache_dir: null
