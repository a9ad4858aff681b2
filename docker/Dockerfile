# esec-lam: the HTTP service (`esec-lam serve`) on a slim Python 3.11 base, as a non-root user.
#
#   docker build -f docker/Dockerfile -t esec-lam .        # from the repository root
#   docker run --rm -p 127.0.0.1:8000:8000 -e ESEC_LAM_WORKERS=2 esec-lam
#   (or: docker compose -f docker/compose.yaml up --build)
#
# Not built here: no Docker engine runs where this file was written. It repeats the README's main
# command step by step (a venv, `pip install -e '.[hands]'`, `pip install --no-deps mediapipe==1.2.3`,
# `python -m perception.detectors.hand_model`), which is what has been run and tested, on
# Debian 12 (bookworm), the same Debian as the machine those steps ran on. Like that command, the
# build needs PyPI (the hand model bundle is built from the mediapipe==0.10.21 wheel fetched by
# `pip download`); the running container needs no network.
FROM python:3.11-slim-bookworm

# mediapipe 1.2.3's libmediapipe.so links libEGL.so.1 and libGLESv2.so.2 (readelf -d: NEEDED), which
# the slim image lacks (the machine the README's steps ran on has them, from these packages). Only
# the hand landmarker (video input) loads it; JSON chains and detections never do.
RUN apt-get update \
    && apt-get install -y --no-install-recommends libegl1 libgles2 \
    && rm -rf /var/lib/apt/lists/*

RUN useradd --create-home --uid 1000 esec \
    && mkdir -p /app /models /data/kb \
    && chown esec:esec /app /models /data/kb

# ESEC_LAM_MODELS: where the hand landmarker bundle is built below and read at run time
# (perception.detectors.hand_model)
ENV PYTHONUNBUFFERED=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PIP_NO_CACHE_DIR=1 \
    VIRTUAL_ENV=/app/.venv \
    PATH=/app/.venv/bin:$PATH \
    ESEC_LAM_MODELS=/models

USER esec
WORKDIR /app

# What the package needs, and nothing else of the checkout (no .git, no local .venv, no tests).
COPY --chown=esec:esec pyproject.toml README.md /app/
COPY --chown=esec:esec kb /app/kb
COPY --chown=esec:esec perception /app/perception
COPY --chown=esec:esec service /app/service

# The README's main command, as separate steps.
RUN python3 -m venv /app/.venv \
    && pip install -q -e '.[hands]' \
    && pip install -q --no-deps mediapipe==1.2.3 \
    && python -m perception.detectors.hand_model \
    && test -s /models/hand_landmarker.task

# A copy of the knowledge base (rules/ and domains/) that the service may change (PUT
# /v1/kb/domains/{name} with ESEC_LAM_TOKEN). An empty named volume mounted on /data/kb is
# filled from here the first time (docker/compose.yaml). Point ESEC_LAM_KB_DIR at it to use it;
# by default the service reads the KB installed with the package (/app/kb).
RUN cp -r /app/kb/rules /app/kb/domains /data/kb/

ENV ESEC_LAM_HOST=0.0.0.0 \
    ESEC_LAM_PORT=8000
EXPOSE 8000

# No curl in the slim image: Python asks /healthz (liveness; /readyz says whether the worker pool serves).
HEALTHCHECK --interval=30s --timeout=5s --start-period=60s --retries=3 \
    CMD ["python", "-c", "import os, urllib.request; urllib.request.urlopen('http://127.0.0.1:' + os.environ.get('ESEC_LAM_PORT', '8000') + '/healthz', timeout=4)"]

CMD ["esec-lam", "serve"]
