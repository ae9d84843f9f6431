# One image for every myolink service and the router; compose.yaml picks the command.
# Built by deploy/container/build-image.sh (make image): BASE is a Debian rootfs made by
# debootstrap, build/wheelhouse the project's wheel and every dependency's, built on the host,
# so that this build needs neither an image registry nor the network.
ARG BASE=localhost/myolink-base:bookworm
FROM ${BASE}
RUN --mount=type=bind,source=build/wheelhouse,target=/wheelhouse \
    python3 -m venv /opt/myolink \
    && /opt/myolink/bin/pip install --no-cache-dir --no-index --find-links /wheelhouse myolink
ENV PATH=/opt/myolink/bin:$PATH PYTHONUNBUFFERED=1
WORKDIR /app
# the deployment's own files: zenoh router settings and the per-host configs compose.yaml names
COPY deploy ./deploy
ENTRYPOINT ["myolink"]
