#!/bin/bash
# dds-security.sh: makes a cell's DDS Security files with openssl (service/README.md, Security).
#
#   tools/dds-security.sh DIR --partition cell-7 [--domain 0] [--daemon sweptd]
#                         [--controller NAME]... [--unauthorised NAME]... [--days 825]
#
# DIR/ca/identity_ca.pem, DIR/ca/permissions_ca.pem    the cell's two CAs (their keys beside them:
#                                                      keep DIR/ca/*_key.pem off the cell's machines)
# DIR/governance.p7s                                   unauthenticated participants refused; discovery,
#                                                      liveliness, metadata and data encrypted; read and
#                                                      write access control on every topic
# DIR/NAME/{cert.pem,key.pem,permissions.p7s}           one per participant (subject CN=NAME,O=swept cell):
#   --daemon NAME       may subscribe swept_Request in PARTITION and publish swept_Reply in PARTITION.reply.*
#   --controller NAME   may publish swept_Request in PARTITION and subscribe swept_Reply in PARTITION.reply.*
#   --unauthorised NAME an identity of the cell with no grant at all (tests: authenticated, not allowed)
# Documents are S/MIME-signed by the permissions CA (openssl smime -sign -text), as Cyclone's
# access-control plugin expects. Running it again over an existing DIR keeps the CAs and adds or
# replaces the named participants.
set -euo pipefail

usage() { sed -n 2,18p "$0" | sed 's/^# \{0,1\}//'; exit 2; }
[ $# -ge 1 ] || usage
dir=$1; shift
partition="" domain=0 daemon=sweptd days=825
controllers=() unauthorised=()
while [ $# -gt 0 ]; do
  case $1 in
    --partition) partition=$2; shift 2 ;;
    --domain) domain=$2; shift 2 ;;
    --daemon) daemon=$2; shift 2 ;;
    --controller) controllers+=("$2"); shift 2 ;;
    --unauthorised) unauthorised+=("$2"); shift 2 ;;
    --days) days=$2; shift 2 ;;
    -h|--help) usage ;;
    *) echo "dds-security.sh: unknown argument '$1'" >&2; usage ;;
  esac
done
if [ -z "$partition" ] || [[ "$partition" == *[\*\?\[\]\\]* ]]; then
  echo "dds-security.sh: --partition: expected the cell's exact partition name (no wildcards), got '$partition'" >&2
  exit 2
fi
for n in "$daemon" "${controllers[@]}" "${unauthorised[@]}"; do
  if ! [[ "$n" =~ ^[A-Za-z0-9._-]+$ ]]; then
    echo "dds-security.sh: participant name: expected letters, digits, '.', '_' or '-', got '$n'" >&2
    exit 2
  fi
done
command -v openssl >/dev/null || { echo "dds-security.sh: openssl not found (tools/install-deps.sh installs it)" >&2; exit 1; }

mkdir -p "$dir/ca"
umask 077
ca="$dir/ca"
newkey() { openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:prime256v1 -out "$1" 2>/dev/null; }
for which in identity permissions; do
  if [ ! -f "$ca/${which}_ca.pem" ]; then
    newkey "$ca/${which}_ca_key.pem"
    openssl req -x509 -new -key "$ca/${which}_ca_key.pem" -days "$days" -sha256 \
      -subj "/O=swept cell/CN=swept ${which} CA" -out "$ca/${which}_ca.pem"
  fi
done
chmod 644 "$ca/identity_ca.pem" "$ca/permissions_ca.pem"

sign() {  # xml -> p7s, signed by the permissions CA
  openssl smime -sign -in "$1" -text -out "$2" -signer "$ca/permissions_ca.pem" -inkey "$ca/permissions_ca_key.pem"
  chmod 644 "$2"
}

now=$(date -u +%Y-%m-%dT%H:%M:%S)
until=$(date -u -d "+$days days" +%Y-%m-%dT%H:%M:%S)

cat > "$dir/governance.xml" <<XML
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains><id>$domain</id></domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>SIGN</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
          <data_protection_kind>ENCRYPT</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
XML
chmod 644 "$dir/governance.xml"
sign "$dir/governance.xml" "$dir/governance.p7s"

# participant NAME RULES: key, certificate, permissions (RULES: the <allow_rule> body, or empty)
participant() {
  local name=$1 rules=$2 out="$dir/$1"
  mkdir -p "$out"
  newkey "$out/key.pem"
  openssl req -new -key "$out/key.pem" -subj "/O=swept cell/CN=$name" -out "$out/cert.csr"
  openssl x509 -req -in "$out/cert.csr" -CA "$ca/identity_ca.pem" -CAkey "$ca/identity_ca_key.pem" \
    -CAcreateserial -days "$days" -sha256 -out "$out/cert.pem" 2>/dev/null
  rm -f "$out/cert.csr"
  local allow=""
  if [ -n "$rules" ]; then
    allow="<allow_rule><domains><id>$domain</id></domains>$rules</allow_rule>"
  fi
  cat > "$out/permissions.xml" <<XML
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="$name">
      <subject_name>CN=$name,O=swept cell</subject_name>
      <validity><not_before>$now</not_before><not_after>$until</not_after></validity>
      $allow
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
XML
  sign "$out/permissions.xml" "$out/permissions.p7s"
  chmod 644 "$out/cert.pem" "$out/permissions.xml"
  echo "dds-security.sh: $out: ${3}"
}

participant "$daemon" "<subscribe><topics><topic>swept_Request</topic></topics><partitions><partition>$partition</partition></partitions></subscribe><publish><topics><topic>swept_Reply</topic></topics><partitions><partition>$partition.reply.*</partition></partitions></publish>" \
  "sweptd: reads requests in '$partition', writes replies in '$partition.reply.*'"
for c in "${controllers[@]}"; do
  participant "$c" "<publish><topics><topic>swept_Request</topic></topics><partitions><partition>$partition</partition></partitions></publish><subscribe><topics><topic>swept_Reply</topic></topics><partitions><partition>$partition.reply.*</partition></partitions></subscribe>" \
    "controller: writes requests in '$partition', reads replies in '$partition.reply.*'"
done
for u in "${unauthorised[@]}"; do
  participant "$u" "" "identity of the cell without any grant"
done
