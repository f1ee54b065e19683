"""The engine: Hydra entry point, config schema and validation, DAG, cache, Dask execution.

It knows no robotics. Stages are found through the DAG configuration (``conf/pipeline``).
"""
