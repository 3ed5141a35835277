#pragma once
// DDS Security files of one participant (sweptd or a controller): the cell's identity CA, this
// participant's certificate and private key, the permissions CA, and the S/MIME-signed governance
// and permissions documents. tools/dds-security.sh makes all of them for a cell. Paths are plain
// file paths (PEM and .p7s); empty `identity_certificate` means DDS Security is off.
#include <string>

namespace swept::service {

struct DdsSecurityFiles {
  std::string identity_ca;
  std::string identity_certificate;
  std::string private_key;
  std::string permissions_ca;
  std::string governance;
  std::string permissions;

  bool enabled() const { return !identity_certificate.empty(); }
  /// The files as tools/dds-security.sh lays them out for participant `name` in `dir`:
  /// ca/identity_ca.pem, ca/permissions_ca.pem, governance.p7s, NAME/{cert.pem,key.pem,permissions.p7s}.
  static DdsSecurityFiles fromCellDir(const std::string& dir, const std::string& name) {
    DdsSecurityFiles f;
    f.identity_ca = dir + "/ca/identity_ca.pem";
    f.permissions_ca = dir + "/ca/permissions_ca.pem";
    f.governance = dir + "/governance.p7s";
    f.identity_certificate = dir + "/" + name + "/cert.pem";
    f.private_key = dir + "/" + name + "/key.pem";
    f.permissions = dir + "/" + name + "/permissions.p7s";
    return f;
  }
};

}  // namespace swept::service
