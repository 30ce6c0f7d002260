<?xml version="1.0" encoding="UTF-8"?>
<!-- A servo drive of another (made-up) vendor, described after the ETG.2000 schema for ravs's
     tests: its defaults split the outputs over two RxPDOs and put the following error and the
     error code in its TxPDO, unlike any built-in mock profile. Not a vendor's file. -->
<EtherCATInfo Version="1.6">
  <Vendor>
    <Id>#x00ACE000</Id>
    <Name>ACME Motion (example)</Name>
  </Vendor>
  <Descriptions>
    <Groups>
      <Group><Type>Servo</Type><Name>Servo drives</Name></Group>
    </Groups>
    <Devices>
      <Device Physics="YY">
        <Type ProductCode="#x00000107" RevisionNo="#x00010002">ACME-SERVO-7</Type>
        <Name>ACME Servo 7 (CiA402)</Name>
        <GroupType>Servo</GroupType>
        <Sm MinSize="34" MaxSize="128" DefaultSize="128" StartAddress="#x1000" ControlByte="#x26" Enable="1">MBoxOut</Sm>
        <Sm MinSize="34" MaxSize="128" DefaultSize="128" StartAddress="#x1080" ControlByte="#x22" Enable="1">MBoxIn</Sm>
        <Sm StartAddress="#x1100" ControlByte="#x64" Enable="1">Outputs</Sm>
        <Sm StartAddress="#x1180" ControlByte="#x20" Enable="1">Inputs</Sm>
        <RxPdo Sm="2" Mandatory="1">
          <Index>#x1600</Index>
          <Name>Outputs: control and position</Name>
          <Entry><Index>#x6040</Index><SubIndex>0</SubIndex><BitLen>16</BitLen><Name>Controlword</Name><DataType>UINT</DataType></Entry>
          <Entry><Index>#x607A</Index><SubIndex>0</SubIndex><BitLen>32</BitLen><Name>Target position</Name><DataType>DINT</DataType></Entry>
        </RxPdo>
        <RxPdo Sm="2">
          <Index>#x1601</Index>
          <Name>Outputs: velocity and mode</Name>
          <Entry><Index>#x60FF</Index><SubIndex>0</SubIndex><BitLen>32</BitLen><Name>Target velocity</Name><DataType>DINT</DataType></Entry>
          <Entry><Index>#x6060</Index><SubIndex>0</SubIndex><BitLen>8</BitLen><Name>Modes of operation</Name><DataType>SINT</DataType></Entry>
        </RxPdo>
        <TxPdo Sm="3" Mandatory="1">
          <Index>#x1A00</Index>
          <Name>Inputs</Name>
          <Entry><Index>#x6041</Index><SubIndex>0</SubIndex><BitLen>16</BitLen><Name>Statusword</Name><DataType>UINT</DataType></Entry>
          <Entry><Index>#x6064</Index><SubIndex>0</SubIndex><BitLen>32</BitLen><Name>Position actual value</Name><DataType>DINT</DataType></Entry>
          <Entry><Index>#x606C</Index><SubIndex>0</SubIndex><BitLen>32</BitLen><Name>Velocity actual value</Name><DataType>DINT</DataType></Entry>
          <Entry><Index>#x60F4</Index><SubIndex>0</SubIndex><BitLen>32</BitLen><Name>Following error actual value</Name><DataType>DINT</DataType></Entry>
          <Entry><Index>#x603F</Index><SubIndex>0</SubIndex><BitLen>16</BitLen><Name>Error code</Name><DataType>UINT</DataType></Entry>
          <Entry><Index>#x6061</Index><SubIndex>0</SubIndex><BitLen>8</BitLen><Name>Modes of operation display</Name><DataType>SINT</DataType></Entry>
        </TxPdo>
        <TxPdo>
          <Index>#x1A01</Index>
          <Name>Inputs 2</Name>
        </TxPdo>
        <Mailbox DataLinkLayer="true">
          <CoE SdoInfo="false" PdoAssign="true" PdoConfig="true" CompleteAccess="false"/>
        </Mailbox>
        <Dc>
          <OpMode>
            <Name>DC</Name>
            <Desc>DC-Synchron</Desc>
            <AssignActivate>#x0300</AssignActivate>
          </OpMode>
        </Dc>
      </Device>
    </Devices>
  </Descriptions>
</EtherCATInfo>
