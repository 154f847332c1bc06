# stepover: the step-over planning service (FastAPI + uvicorn, planner process pool).
#   docker build -t stepover .
#   docker run -p 8000:8000 -e STEPOVER_WORKERS=2 stepover
#   docker build --build-arg EXTRAS=robots -t stepover .   # with the Talos built-in (+400 MB)
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    OPENBLAS_NUM_THREADS=1 \
    OMP_NUM_THREADS=1 \
    MKL_NUM_THREADS=1

# A fixed, unprivileged user: the service needs no root and writes nothing.
RUN useradd --create-home --uid 10001 --user-group stepover

WORKDIR /opt/stepover
COPY pyproject.toml README.md ./
COPY planner ./planner
COPY app ./app
ARG EXTRAS=
RUN pip install ".${EXTRAS:+[$EXTRAS]}" && rm -rf /root/.cache

USER stepover
EXPOSE 8000

# python, not curl: the slim image has no curl. /healthz answers even while the pool is busy.
HEALTHCHECK --interval=30s --timeout=5s --start-period=60s --retries=3 \
    CMD ["python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/healthz', timeout=4)"]

CMD ["stepover", "serve", "--host", "0.0.0.0", "--port", "8000"]
