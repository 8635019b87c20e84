# Software environment for `snakemake --use-conda` (clusters without the project venv).
# The same pins as requirements.lock; the local path (the README's install) does not use it.
# Not exercised by the tests here: this machine has no conda.
channels:
  - conda-forge
dependencies:
  - python=3.11
  - pip
  - pip:
      - -r ../../requirements.lock
      - -e ../..
