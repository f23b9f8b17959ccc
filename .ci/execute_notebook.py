"""Executes a notebook with nbclient (its cells raise on the first error): `.ci/run` runs
examples/tour.ipynb with it so the notebook cannot rot."""
import sys, time, nbformat
from nbclient import NotebookClient
nb = nbformat.read(sys.argv[1], as_version=4)
t = time.time()
NotebookClient(nb, timeout=600, kernel_name="python3").execute()
print(f"executed {sys.argv[1]} in {time.time()-t:.1f} s")
