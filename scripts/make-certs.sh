#!/usr/bin/env bash
# Make a private CA and the TLS certificates of a jde-nav stack (openssl only).
#
# usage: scripts/make-certs.sh DIR [HOST ...]
#   DIR/ca.pem, ca.key          the CA (keep ca.key offline once the certificates exist)
#   DIR/router.pem, router.key  the router's certificate, valid for "router" (the Compose
#                               service), localhost, 127.0.0.1, ::1 and every HOST given
#                               (name or IP address of the router machine)
#   DIR/client.pem, client.key  a client certificate for mutual TLS (JDE_TLS_MTLS=1)
#   DIR/router.env, client.env  the certificates (no key) as JDE_TLS_*_DATA lines (base64) for
#                               Compose env_file; Compose hands the router DIR/router.key as a
#                               file secret (compose.yaml), never through an environment
# Private keys and env files are mode 0600, DIR 0700. Valid 825 days; rerun to renew.
# Then: jde up --secrets S --router tls/127.0.0.1:7447 --tls-ca DIR/ca.pem \
#           --tls-cert DIR/router.pem --tls-key DIR/router.key
set -euo pipefail
[[ $# -ge 1 && "$1" != -* ]] || { sed -n '2,16p' "$0" >&2; exit 2; }
dir="$1"; shift
command -v openssl >/dev/null || { echo "make-certs.sh: openssl is missing" >&2; exit 2; }
umask 077
mkdir -p "$dir"; chmod 700 "$dir"; cd "$dir"
days=825
san="DNS:router,DNS:localhost,IP:127.0.0.1,IP:::1"
for host in "$@"; do
    if [[ "$host" =~ ^[0-9.]+$ || "$host" == *:* ]]; then san+=",IP:$host"; else san+=",DNS:$host"; fi
done
key() { openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$1" 2>/dev/null; }

key ca.key
openssl req -x509 -new -key ca.key -sha256 -days "$days" -subj "/CN=jde-nav local CA" \
    -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign" \
    -out ca.pem 2>/dev/null

sign() {  # name, common name, extensions
    key "$1.key"
    openssl req -new -key "$1.key" -subj "/CN=$2" -out "$1.csr" 2>/dev/null
    printf '%s\n' "$3" > "$1.ext"
    openssl x509 -req -in "$1.csr" -CA ca.pem -CAkey ca.key -CAcreateserial -sha256 \
        -days "$days" -extfile "$1.ext" -out "$1.pem" 2>/dev/null
    rm -f "$1.csr" "$1.ext"
}
sign router router "basicConstraints=CA:FALSE
keyUsage=critical,digitalSignature
extendedKeyUsage=serverAuth
subjectAltName=$san"
sign client jde-client "basicConstraints=CA:FALSE
keyUsage=critical,digitalSignature
extendedKeyUsage=clientAuth"
rm -f ca.srl
chmod 644 ca.pem router.pem client.pem

b64() { base64 -w0 "$1"; }
# Public data only: a private key in an env file would sit in the router's environment.
printf 'JDE_TLS_CA_DATA=%s\nJDE_TLS_CERT_DATA=%s\n' "$(b64 ca.pem)" "$(b64 router.pem)" \
    > router.env
printf 'JDE_TLS_CA_DATA=%s\n' "$(b64 ca.pem)" > client.env
echo "certificates in $dir: ca.pem, router.pem/key ($san), client.pem/key; router.env, client.env"
