# One Dockerfile, two images (a robot's computer needs neither the viewer nor the figures):
#   docker build -t telehaptic .                          everything: sim, run, experiment, view
#   docker build --target roles -t telehaptic:roles .     slave, master, netem only (compose.yaml):
#                                                          no Rerun viewer binary, no matplotlib
#   docker run --rm telehaptic sim --map map2
# Dependencies come from config/lock/runtime.txt, hash-checked: an image built a month later
# has the same versions. Roles on separate hosts: see compose.yaml and docs/containers.md.
FROM python:3.11-slim-bookworm AS base
ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    MPLBACKEND=Agg \
    PATH=/opt/venv/bin:$PATH
# openssl: `telehaptic certs` makes the TLS certificates with it
RUN apt-get update && apt-get install -y --no-install-recommends openssl \
 && rm -rf /var/lib/apt/lists/* \
 && useradd --create-home --uid 10001 teleop

# The dependencies, in a venv of their own, before the sources: a code change does not
# reinstall them.
FROM base AS deps
# a C compiler for the compiled perception (slave/_perception.pyx), in this stage only: the
# images take the venv from here, not the compiler; Python's headers too where the base lacks
# them (a Debian python3.11 in place of python.org's build)
RUN apt-get update && apt-get install -y --no-install-recommends gcc libc6-dev \
 && { test -f "$(python -c 'import sysconfig; print(sysconfig.get_paths()["include"])')/Python.h" \
      || apt-get install -y --no-install-recommends libpython3.11-dev; } \
 && rm -rf /var/lib/apt/lists/*
COPY config/lock/runtime.txt /tmp/runtime.txt
RUN python -m venv /opt/venv && /opt/venv/bin/pip install --require-hashes -r /tmp/runtime.txt
WORKDIR /src
COPY pyproject.toml README.md ./
COPY common/ common/
COPY master/ master/
COPY slave/ slave/
COPY netem/ netem/
COPY telehaptic/ telehaptic/
COPY config/ config/
RUN /opt/venv/bin/pip install --no-deps . && rm -rf /src

# What the roles need: the viewer binary that rerun-sdk ships (~280 MB: a role logs
# through the SDK and spawns no viewer) and the figures' matplotlib are removed.
FROM deps AS roles-venv
# (packaging stays: dask needs it, and the roles image runs a sweep's scheduler and workers too)
RUN /opt/venv/bin/pip uninstall -y matplotlib contourpy cycler fonttools kiwisolver pyparsing \
    python-dateutil tzdata \
 && rm -f /opt/venv/lib/python3.11/site-packages/rerun_cli/rerun \
 && /opt/venv/bin/pip uninstall -y setuptools pip

FROM base AS roles
COPY --from=roles-venv /opt/venv /opt/venv
WORKDIR /home/teleop
# 7447: the slave's Zenoh listener; 7448: the relay's listener; 7449: the relay's control port
EXPOSE 7447 7448 7449
# the command runs as the owner of /runs, the report folder (telehaptic/run/container.py)
ENTRYPOINT ["python", "-m", "telehaptic.run.container"]
CMD ["--help"]

# The default (last) target: everything, the Rerun viewer included.
FROM base AS full
COPY --from=deps /opt/venv /opt/venv
WORKDIR /home/teleop
EXPOSE 7447 7448 7449
ENTRYPOINT ["python", "-m", "telehaptic.run.container"]
CMD ["--help"]
