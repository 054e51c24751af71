# conda users: `conda env create -f environment.yml && conda activate forcelab && pip install -e ".[test,cluster]"`
# Same pins as pyproject.toml.
name: forcelab
channels:
  - conda-forge
dependencies:
  - python=3.11
  - ffmpeg
  - pip
  - pip:
      - mujoco==4.0.1
      - numpy==2.4.6
      - scipy==1.17.1
      - matplotlib==3.11.2
      - mediapy==1.2.7
      - nbgrader==0.9.6
      - jupyterlab==4.6.7
      - notebook==7.6.6
      - nbformat==5.11.1
      - nbclient==0.11.0
      - nbconvert==7.18.0
      - ipykernel==7.4.0
      - traitlets==5.16.1
      - packaging==26.4
      - latex2mathml==3.81.1
      - pytest==9.2.0
      - pytest-timeout==2.4.0
      - ruff==0.17.7
      - psycopg2-binary==2.9.10
      - dask==2026.8.0
      - distributed==2026.8.0
      - playwright==1.65.2
