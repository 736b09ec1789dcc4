"""The benchmark layer: trials, runners (local processes, Ray), results, report, plots.

- trials.py        what a trial is, its seed (scene, repeat), its row; the default trial (solve)
- scenes.py        --scenes arguments -> scene files (families generated into the run folder)
- results.py       trials.csv (append + fsync per row, torn-tail repair) and run.json
- local.py         N spawned worker processes; a dead or hung worker costs only its trial
- ray_backend.py   the same trials as Ray tasks
- lock.py          one writer per --out folder (flock on OUT/bench.lock, the holder's pid in it)
- runner.py        run_bench: plan, skip what is done (a crash reruns once), dispatch, write
- progress.py      the live line on stderr
- stats.py         per (family, policy) success and time statistics
- report.py        report.md beside the paper's figures; plots.py: the PNGs
- cli.py           the `bench` and `report` subcommands
"""
