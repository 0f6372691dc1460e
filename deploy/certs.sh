#!/usr/bin/env bash
# Test certificates for the split deployment: a throw-away CA, the router's server certificate
# (CN and DNS name "router") and one client certificate per identity. The Zenoh router's ACL
# tells identities apart by certificate common name (deploy/zenoh/router.json5).
# Usage: deploy/certs.sh DIR [IDENTITY...]   (default identities: ground air rogue)
# Writes DIR/<name>/{ca.pem,node.pem,node.key} for name in router + identities: mount one such
# folder at /etc/hexa/certs in a container. Never commit the output (deploy/.gitignore).
set -euo pipefail
dir="${1:?usage: certs.sh DIR [IDENTITY...]}"
shift
ids=("$@")
[ ${#ids[@]} -gt 0 ] || ids=(ground air rogue)
uid="${HEXA_UID:-10001}"   # the image's user: it must read its key
mkdir -p "$dir"
cd "$dir"
days=30
openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -days "$days" \
    -subj "/CN=hexa test CA" -keyout ca.key -out ca.pem 2>/dev/null
issue() { # name, extensions
    local name="$1" ext="$2"
    mkdir -p "$name"
    openssl req -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes \
        -subj "/CN=$name" -keyout "$name/node.key" -out "$name/node.csr" 2>/dev/null
    printf '%s\n' "$ext" > "$name/ext.cnf"
    openssl x509 -req -in "$name/node.csr" -CA ca.pem -CAkey ca.key -CAcreateserial \
        -days "$days" -extfile "$name/ext.cnf" -out "$name/node.pem" 2>/dev/null
    rm -f "$name/node.csr" "$name/ext.cnf"
    cp ca.pem "$name/ca.pem"
    chmod 0600 "$name/node.key"
    if [ "$(id -u)" = 0 ]; then chown -R "$uid:$uid" "$name"; else chmod 0644 "$name/node.key"; fi
}
issue router "subjectAltName=DNS:router,DNS:localhost,IP:127.0.0.1
extendedKeyUsage=serverAuth"
for id in "${ids[@]}"; do
    issue "$id" "extendedKeyUsage=clientAuth"
done
rm -f ca.srl
chmod 0600 ca.key
echo "certs: CA and router, ${ids[*]} in $dir"
