# esec-lam: the same install steps as the README, on a slim Python base, as a non-root user.
FROM python:3.11-slim
RUN useradd --create-home --uid 1000 esec
WORKDIR /app
COPY --chown=esec:esec . /app
RUN python3 -m venv /app/.venv && /app/.venv/bin/pip install -q --no-cache-dir -e /app
USER esec
ENV PATH="/app/.venv/bin:${PATH}"
# Until the HTTP service exists (issue 5) the image runs the command line.
HEALTHCHECK CMD esec-lam kb check >/dev/null || exit 1
ENTRYPOINT ["esec-lam"]
CMD ["infer"]
