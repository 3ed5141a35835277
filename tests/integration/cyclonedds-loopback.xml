<?xml version="1.0" encoding="UTF-8"?>
<!-- Keeps the service's test and bench traffic on loopback: lo only, no multicast, unicast
     discovery of 127.0.0.1. Passed as CYCLONEDDS_URI by run_isolated.sh and swept-bench service. -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces><NetworkInterface name="lo"/></Interfaces>
      <AllowMulticast>false</AllowMulticast>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>40</MaxAutoParticipantIndex>
      <Peers><Peer Address="127.0.0.1"/></Peers>
    </Discovery>
  </Domain>
</CycloneDDS>
