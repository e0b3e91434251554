# One image for every role: slave, master, netem (and sim/experiment).
#   docker build -t telehaptic .
#   docker run --rm telehaptic sim --map map2
# Roles on separate hosts: see compose.yaml and README "Two machines".
FROM python:3.11-slim-bookworm

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    MPLBACKEND=Agg

# openssl: `telehaptic certs` makes the TLS certificates with it
RUN apt-get update && apt-get install -y --no-install-recommends openssl \
 && rm -rf /var/lib/apt/lists/*

WORKDIR /opt/telehaptic
# Dependencies first, so that a code change does not reinstall them.
COPY pyproject.toml README.md ./
RUN mkdir -p common master slave netem telehaptic config \
 && for d in common master slave netem telehaptic config; do touch $d/__init__.py; done \
 && pip install . \
 && pip uninstall -y telehaptic
COPY common/ common/
COPY master/ master/
COPY slave/ slave/
COPY netem/ netem/
COPY telehaptic/ telehaptic/
COPY config/ config/
RUN pip install --no-deps . && useradd --create-home --uid 10001 teleop
USER teleop
WORKDIR /home/teleop
# 7447: the slave's Zenoh listener; 7448: the relay's listener; 7449: the relay's control port
EXPOSE 7447 7448 7449
ENTRYPOINT ["telehaptic"]
CMD ["--help"]
