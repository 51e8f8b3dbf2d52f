# A stand-in for the official postgres image, from Debian's PostgreSQL: the same
# POSTGRES_USER / POSTGRES_PASSWORD / POSTGRES_DB initialisation, PGDATA and command.
ARG BASE
FROM ${BASE}
# Debian's package would create a cluster of its own at install; the entrypoint makes
# the one in PGDATA instead, as the official image does.
RUN mkdir -p /etc/postgresql-common \
    && echo "create_main_cluster = false" > /etc/postgresql-common/createcluster.conf \
    && apt-get update \
    && apt-get install -y --no-install-recommends postgresql-15 \
    && rm -rf /var/lib/apt/lists/* \
    && mkdir -p /docker-entrypoint-initdb.d
COPY postgres-entrypoint.sh /usr/local/bin/docker-entrypoint.sh
ENV PATH=/usr/lib/postgresql/15/bin:$PATH \
    PGDATA=/var/lib/postgresql/data
VOLUME /var/lib/postgresql/data
STOPSIGNAL SIGINT
EXPOSE 5432
ENTRYPOINT ["docker-entrypoint.sh"]
CMD ["postgres"]
