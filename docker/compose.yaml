# esec-lam HTTP service (`esec-lam serve`), built from the repository root with docker/Dockerfile.
#
#   ESEC_LAM_TOKEN=$(openssl rand -hex 16) docker compose -f docker/compose.yaml up --build -d
#   curl -s localhost:8000/readyz
#   curl -s -X POST 'localhost:8000/v1/infer?horizon=3' -H 'content-type: application/json' \
#        --data @kb/examples/pick_and_place.json
#
# Not run here: no Docker engine runs where this file was written; it only wires up the image
# of docker/Dockerfile (the README's install steps) with the settings of service/settings.py.
#
# Variables read from the shell or from docker/.env (compose's project directory is docker/):
#   ESEC_LAM_TOKEN    bearer token for changing the knowledge base (PUT /v1/kb/domains/{name},
#                     POST /v1/kb/reload); unset or empty: changes are disabled (403). Never commit it.
#   ESEC_LAM_WORKERS  solver processes (default 2; about 120 MB of memory each)
#   ESEC_LAM_BIND     host address the port is published on (default 127.0.0.1: this machine only;
#                     0.0.0.0 publishes it to the network, and /v1/infer has no authentication)
name: esec-lam

services:
  esec-lam:
    build:
      context: ..                 # the repository root
      dockerfile: docker/Dockerfile
    image: esec-lam:latest
    ports:
      - "${ESEC_LAM_BIND:-127.0.0.1}:8000:8000"
    environment:
      ESEC_LAM_HOST: 0.0.0.0
      ESEC_LAM_PORT: "8000"
      ESEC_LAM_WORKERS: ${ESEC_LAM_WORKERS:-2}
      ESEC_LAM_TOKEN: ${ESEC_LAM_TOKEN:-}
      # the writable knowledge base copy on the `kb` volume below
      ESEC_LAM_KB_DIR: /data/kb
    volumes:
      # A named volume: empty on first use, Docker fills it from the image's /data/kb (the rules/
      # and domains/ shipped with the package). Domains installed over HTTP live here and survive
      # restarts and rebuilds; `docker compose down -v` drops them (the next start begins again from
      # the shipped KB). A bind mount (./kb-data:/data/kb) is NOT filled: copy kb/rules and
      # kb/domains into it first, writable by uid 1000.
      - kb:/data/kb
    healthcheck:
      test: ["CMD", "python", "-c",
             "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/healthz', timeout=4)"]
      interval: 30s
      timeout: 5s
      start_period: 60s
      retries: 3
    restart: unless-stopped
    stop_grace_period: 30s        # running solves finish; the pool shuts down with the server

volumes:
  kb:
