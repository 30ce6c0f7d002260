<?xml version="1.0" encoding="UTF-8"?>
<!-- The ravs mock's drive-b, drive-fixed and dio8 profiles, described after the ETG.2000
     schema (written for ravs's tests; not a vendor's file). -->
<EtherCATInfo Version="1.6">
  <Vendor>
    <Id>#x00000A55</Id>
    <Name>ravs mock devices</Name>
  </Vendor>
  <Descriptions>
    <Groups>
      <Group><Type>Drives</Type><Name>Servo drives</Name></Group>
      <Group><Type>IO</Type><Name>Digital I/O</Name></Group>
    </Groups>
    <Devices>
      <Device Physics="YY">
        <Type ProductCode="#x00402002" RevisionNo="#x00020001">RAVS-DRIVE-B</Type>
        <Name>ravs mock CiA402 drive B</Name>
        <GroupType>Drives</GroupType>
        <Sm MinSize="34" MaxSize="128" DefaultSize="128" StartAddress="#x1000" ControlByte="#x26" Enable="1">MBoxOut</Sm>
        <Sm MinSize="34" MaxSize="128" DefaultSize="128" StartAddress="#x1080" ControlByte="#x22" Enable="1">MBoxIn</Sm>
        <Sm StartAddress="#x1100" ControlByte="#x64" Enable="1">Outputs</Sm>
        <Sm StartAddress="#x1180" ControlByte="#x20" Enable="1">Inputs</Sm>
        <RxPdo Sm="2" Mandatory="1">
          <Index>#x1600</Index>
          <Name>RxPDO 1</Name>
          <Entry><Index>#x6040</Index><SubIndex>0</SubIndex><BitLen>16</BitLen><Name>Controlword</Name><DataType>UINT</DataType></Entry>
          <Entry><Index>#x607A</Index><SubIndex>0</SubIndex><BitLen>32</BitLen><Name>Target position</Name><DataType>DINT</DataType></Entry>
          <Entry><Index>#x60FF</Index><SubIndex>0</SubIndex><BitLen>32</BitLen><Name>Target velocity</Name><DataType>DINT</DataType></Entry>
          <Entry><Index>#x6060</Index><SubIndex>0</SubIndex><BitLen>8</BitLen><Name>Modes of operation</Name><DataType>SINT</DataType></Entry>
        </RxPdo>
        <RxPdo>
          <Index>#x1601</Index>
          <Name>RxPDO 2</Name>
        </RxPdo>
        <TxPdo Sm="3" Mandatory="1">
          <Index>#x1A00</Index>
          <Name>TxPDO 1</Name>
          <Entry><Index>#x6041</Index><SubIndex>0</SubIndex><BitLen>16</BitLen><Name>Statusword</Name><DataType>UINT</DataType></Entry>
          <Entry><Index>#x6064</Index><SubIndex>0</SubIndex><BitLen>32</BitLen><Name>Position actual value</Name><DataType>DINT</DataType></Entry>
          <Entry><Index>#x606C</Index><SubIndex>0</SubIndex><BitLen>32</BitLen><Name>Velocity actual value</Name><DataType>DINT</DataType></Entry>
          <Entry><Index>#x6061</Index><SubIndex>0</SubIndex><BitLen>8</BitLen><Name>Modes of operation display</Name><DataType>SINT</DataType></Entry>
        </TxPdo>
        <Mailbox DataLinkLayer="true">
          <CoE SdoInfo="false" PdoAssign="true" PdoConfig="true" CompleteAccess="false"/>
        </Mailbox>
        <Dc>
          <OpMode>
            <Name>DC</Name>
            <Desc>DC-Synchron</Desc>
            <AssignActivate>#x0300</AssignActivate>
            <CycleTimeSync0 Factor="1">0</CycleTimeSync0>
            <ShiftTimeSync0>0</ShiftTimeSync0>
          </OpMode>
          <OpMode>
            <Name>FreeRun</Name>
            <Desc>SM-synchron</Desc>
            <AssignActivate>#x0000</AssignActivate>
          </OpMode>
        </Dc>
      </Device>
      <Device Physics="YY">
        <Type ProductCode="#x00402003" RevisionNo="#x00010003">RAVS-DRIVE-FIXED</Type>
        <Name>ravs mock CiA402 drive, fixed PDOs</Name>
        <GroupType>Drives</GroupType>
        <RxPdo Fixed="1" Sm="2" Mandatory="1">
          <Index>#x1600</Index>
          <Name>RxPDO fixed</Name>
          <Entry><Index>#x6040</Index><SubIndex>0</SubIndex><BitLen>16</BitLen><Name>Controlword</Name></Entry>
          <Entry><Index>#x607A</Index><SubIndex>0</SubIndex><BitLen>32</BitLen><Name>Target position</Name></Entry>
        </RxPdo>
        <TxPdo Fixed="1" Sm="3" Mandatory="1">
          <Index>#x1A00</Index>
          <Name>TxPDO fixed</Name>
          <Entry><Index>#x6041</Index><SubIndex>0</SubIndex><BitLen>16</BitLen><Name>Statusword</Name></Entry>
          <Entry><Index>#x6064</Index><SubIndex>0</SubIndex><BitLen>32</BitLen><Name>Position actual value</Name></Entry>
          <Entry><Index>#x603F</Index><SubIndex>0</SubIndex><BitLen>16</BitLen><Name>Error code</Name></Entry>
        </TxPdo>
        <Mailbox><CoE PdoAssign="false" PdoConfig="false"/></Mailbox>
        <Dc><OpMode><Name>DC</Name><Desc>DC-Synchron</Desc><AssignActivate>#x0300</AssignActivate></OpMode></Dc>
      </Device>
      <Device Physics="YY">
        <Type ProductCode="#x00000808" RevisionNo="#x00010000">RAVS-DIO8</Type>
        <Name>ravs mock 8-channel digital I/O</Name>
        <GroupType>IO</GroupType>
        <Sm StartAddress="#x1100" ControlByte="#x64" Enable="1">Outputs</Sm>
        <Sm StartAddress="#x1180" ControlByte="#x20" Enable="1">Inputs</Sm>
        <RxPdo Fixed="1" Sm="0">
          <Index>#x1600</Index>
          <Name>Outputs</Name>
          <Entry><Index>#x7000</Index><SubIndex>1</SubIndex><BitLen>1</BitLen><Name>Output 1</Name><DataType>BOOL</DataType></Entry>
          <Entry><Index>#x7000</Index><SubIndex>2</SubIndex><BitLen>1</BitLen><Name>Output 2</Name><DataType>BOOL</DataType></Entry>
          <Entry><Index>#x0</Index><BitLen>6</BitLen></Entry>
        </RxPdo>
        <TxPdo Fixed="1" Sm="1">
          <Index>#x1A00</Index>
          <Name>Inputs</Name>
          <Entry><Index>#x6000</Index><SubIndex>1</SubIndex><BitLen>1</BitLen><Name>Input 1</Name><DataType>BOOL</DataType></Entry>
          <Entry><Index>#x0</Index><BitLen>7</BitLen></Entry>
        </TxPdo>
      </Device>
    </Devices>
  </Descriptions>
</EtherCATInfo>
