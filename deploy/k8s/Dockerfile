# The image deploy/k8s/reproduce-job.yaml runs: the xtask binary alone (it
# needs no file of the repository at run time).
#   docker build -f deploy/k8s/Dockerfile -t beenav-xtask .
FROM rust:1.88-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --package xtask

FROM debian:bookworm-slim
COPY --from=build /src/target/release/xtask /usr/local/bin/xtask
ENTRYPOINT []
