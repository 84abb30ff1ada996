# One image for every Actuate service: the `actuate` binary and the scenario files.
# Build: docker build -f docker/Dockerfile -t actuate .
FROM rust:1.88-bookworm AS build
WORKDIR /src
COPY . .
# The store's queries are checked against the committed .sqlx/ data: no database at build.
RUN cargo build --release -p actuate-cli && strip target/release/actuate

FROM debian:bookworm-slim
RUN useradd --create-home --uid 10001 actuate
COPY --from=build /src/target/release/actuate /usr/local/bin/actuate
COPY configs /opt/actuate/configs
WORKDIR /opt/actuate
USER actuate
ENTRYPOINT ["actuate"]
