# stepover: the step-over planning service (FastAPI + uvicorn, planner process pool).
#   docker build -t stepover .
#   docker run -p 8000:8000 -e STEPOVER_WORKERS=2 stepover
#   docker build --build-arg EXTRAS=robots -t stepover .   # with the Talos built-in (+400 MB)
#   docker build --build-arg EXTRAS=sweep -t stepover .    # POST /v1/envelope's sweeps on Dask
#     (without it they run in the server process, one node after the other)
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    OPENBLAS_NUM_THREADS=1 \
    OMP_NUM_THREADS=1 \
    MKL_NUM_THREADS=1

# A fixed, unprivileged user: the service needs no root and writes nothing (the cache
# below is filled at build time and only read).
RUN useradd --create-home --uid 10001 --user-group stepover

WORKDIR /opt/stepover
COPY pyproject.toml README.md ./
COPY planner ./planner
COPY app ./app
ARG EXTRAS=
# The second stage's node functions are compiled here, once, into the image's cache
# (planner.optimisation.kernels): a worker then loads them in milliseconds and needs no
# compiler. gcc is installed for this step only and removed in the same layer.
ENV STEPOVER_CACHE_DIR=/opt/stepover-cache
RUN pip install ".${EXTRAS:+[$EXTRAS]}" && rm -rf /root/.cache \
    && apt-get update -qq && apt-get install -y -qq --no-install-recommends gcc libc6-dev >/dev/null \
    && python -c "from planner.optimisation.kernels import kernels; k = kernels(); print(k.note); assert k.compiled" \
    && apt-get purge -y -qq gcc libc6-dev && apt-get autoremove -y -qq && rm -rf /var/lib/apt/lists/* \
    && chmod -R a+rX /opt/stepover-cache

USER stepover
EXPOSE 8000

# python, not curl: the slim image has no curl. /healthz answers even while the pool is busy.
HEALTHCHECK --interval=30s --timeout=5s --start-period=60s --retries=3 \
    CMD ["python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/healthz', timeout=4)"]

CMD ["stepover", "serve", "--host", "0.0.0.0", "--port", "8000"]
