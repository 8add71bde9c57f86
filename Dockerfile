# One image for every service of docker-compose.yml (migrate, api, worker, dashboard): they
# differ only by command. tcopt is installed as a package, as anywhere else: the build stage
# makes its wheel (pip compiles the rollout loop, core/native, with g++ and CMake; portable
# x86-64 code), the runtime stage installs it without a compiler. MuJoCo renders offscreen
# through OSMesa (reports, `tcopt render`).
FROM python:3.11-slim AS build
RUN apt-get update \
    && apt-get install -y --no-install-recommends g++ \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY pyproject.toml README.md CMakeLists.txt ./
COPY core core
COPY services services
RUN pip wheel --no-cache-dir --no-deps -w /wheels .

FROM python:3.11-slim
RUN apt-get update \
    && apt-get install -y --no-install-recommends libosmesa6 libgl1 libglib2.0-0 libgomp1 \
    && rm -rf /var/lib/apt/lists/* \
    && useradd --create-home --uid 1000 tcopt
COPY --from=build /wheels /wheels
RUN pip install --no-cache-dir /wheels/*.whl && rm -rf /wheels && mkdir /data && chown tcopt /data

ENV PYTHONUNBUFFERED=1 MUJOCO_GL=osmesa TCOPT_DATA_DIR=/data
USER tcopt
WORKDIR /home/tcopt
EXPOSE 8000 8080
CMD ["python", "-m", "services.api", "--host", "0.0.0.0", "--port", "8000"]
