# One image for every service of docker-compose.yml (migrate, api, worker, dashboard): they
# differ only by command. MuJoCo renders offscreen through OSMesa (reports, `tcopt render`);
# g++ compiles the native rollout loop (core/native), for any x86-64 host (no -march=native).
FROM python:3.11-slim

RUN apt-get update \
    && apt-get install -y --no-install-recommends libosmesa6 libgl1 libglib2.0-0 g++ \
    && rm -rf /var/lib/apt/lists/* \
    && useradd --create-home --uid 1000 tcopt

WORKDIR /app
COPY pyproject.toml README.md alembic.ini ./
COPY core core
COPY services services
COPY migrations migrations
RUN pip install --no-cache-dir -e . && TCOPT_NATIVE_FLAGS=-O2 python -m core.native.build \
    && mkdir /data && chown tcopt /data

ENV PYTHONUNBUFFERED=1 MUJOCO_GL=osmesa TCOPT_DATA_DIR=/data
USER tcopt
EXPOSE 8000 8080
CMD ["python", "-m", "services.api", "--host", "0.0.0.0", "--port", "8000"]
