# conda-forge equivalent of pyproject.toml:  conda env create -f environment.yml
name: actionkit
channels:
  - conda-forge
dependencies:
  - python>=3.11
  - pip
  - numpy>=1.26,<3
  - scipy>=1.11,<2
  - jax>=0.4.36,<0.11
  - matplotlib-base>=3.8,<4
  - colour-science>=0.4.4,<0.5
  - tqdm>=4.66,<5
  # test extra
  - pytest>=8,<10
  - hypothesis>=6.100,<7
  - nbval>=0.11,<0.12
  - nbclient>=0.10,<0.12
  - nbformat>=5.9,<6
  - ipykernel>=6.29,<8
  - pip:
      - -e .
