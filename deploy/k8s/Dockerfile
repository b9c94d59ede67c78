# The image the Jobs run: clothbake on PATH, and sh for the pods' commands.
# Build from the repository's root:
#   docker build -f deploy/k8s/Dockerfile -t REGISTRY/clothbake:TAG .
FROM rust:1.90-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --locked -p cloth-cli

FROM debian:bookworm-slim
COPY --from=build /src/target/release/clothbake /usr/local/bin/clothbake
CMD ["clothbake", "--help"]
