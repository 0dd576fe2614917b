# Software stack of every rule (used with --software-deployment-method conda; UNTESTED here: no
# conda on the build machine, and the editable install below assumes pip resolves ../.. from
# this file). Without conda the rules use the current Python environment (pip install -e .).
channels: [conda-forge]
dependencies:
  - python>=3.11
  - numpy>=1.26
  - scipy>=1.11
  - numba>=0.60
  - scikit-learn>=1.4
  - pandas>=2.1
  - h5py>=3.10
  - pyyaml>=6.0
  - jsonschema>=4.20
  - matplotlib>=3.8
  - threadpoolctl>=3.2
  - pip
  - pip:
      - -e ../..
