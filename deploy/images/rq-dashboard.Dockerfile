# A stand-in for the cjlapao/rq-dashboard image: rq-dashboard from PyPI in a
# virtualenv, its versions pinned in rq-dashboard.txt.
ARG BASE
FROM ${BASE}
COPY rq-dashboard.txt /tmp/rq-dashboard.txt
RUN python3 -m venv /opt/rq-dashboard \
    && /opt/rq-dashboard/bin/pip install -q --no-cache-dir -r /tmp/rq-dashboard.txt \
    && rm /tmp/rq-dashboard.txt
ENV PATH=/opt/rq-dashboard/bin:$PATH
EXPOSE 9181
ENTRYPOINT ["rq-dashboard"]
