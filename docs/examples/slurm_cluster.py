"""Start a Dask cluster on SLURM with dask-jobqueue and print its scheduler address.

    pip install dask-jobqueue
    python docs/examples/slurm_cluster.py &          # keeps the cluster up while it runs
    brachiate sweep docs/examples/sweep.toml --scheduler tcp://HOST:PORT --out /shared/scratch/sweep

Not tested here (no SLURM in CI). Adjust the queue, account and sizes to your site.
The run folders are written by the workers: --out must be on a file system all nodes see.
"""

import time

from dask_jobqueue import SLURMCluster

cluster = SLURMCluster(
    queue="normal",  # your partition
    account="myproject",  # your account, if the site needs one
    cores=16,  # cores per job
    processes=4,  # Dask workers per job: each runs one evolution run at a time
    memory="32GB",
    walltime="04:00:00",
    # each worker simulates with numba threads; give each its share of the job's cores
    job_script_prologue=["export NUMBA_NUM_THREADS=4", "source ~/brachiate/.venv/bin/activate"],
)
cluster.scale(jobs=8)  # 8 jobs x 4 workers = 32 runs at once
print(cluster.scheduler_address, flush=True)
while True:
    time.sleep(60)
