# Software stack of every rule (used with --software-deployment-method conda).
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
