<?xml version="1.0" encoding="UTF-8"?>
<!-- Test description of a digital I/O terminal without mailbox in the ETG.2000 layout: process
     data on SM0 (outputs) and SM1 (inputs), no DC. Invented for inkcell's tests. -->
<EtherCATInfo xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
              xsi:noNamespaceSchemaLocation="EtherCATInfo.xsd" Version="1.6">
  <Vendor>
    <Id>15048705</Id>
    <Name>Testbench Servo Systems</Name>
  </Vendor>
  <Descriptions>
    <Groups>
      <Group><Type>TIO</Type><Name>Digital I/O</Name></Group>
    </Groups>
    <Devices>
      <Device Physics="YY">
        <Type ProductCode="#x00001010" RevisionNo="#x00000002">TIO-8</Type>
        <Name>TIO-8 valve and e-stop terminal</Name>
        <GroupType>TIO</GroupType>
        <Fmmu>Outputs</Fmmu>
        <Fmmu>Inputs</Fmmu>
        <Sm StartAddress="#x0F00" ControlByte="#x44" Enable="1">Outputs</Sm>
        <Sm StartAddress="#x1000" ControlByte="#x00" Enable="1">Inputs</Sm>
        <RxPdo Fixed="1" Mandatory="1" Sm="0">
          <Index>#x1600</Index>
          <Name>Outputs</Name>
          <Entry><Index>#x7000</Index><SubIndex>1</SubIndex><BitLen>1</BitLen><Name>Ink valve</Name><DataType>BOOL</DataType></Entry>
          <Entry><Index>#x0</Index><BitLen>7</BitLen></Entry>
        </RxPdo>
        <TxPdo Fixed="1" Mandatory="1" Sm="1">
          <Index>#x1A00</Index>
          <Name>Inputs</Name>
          <Entry><Index>#x6000</Index><SubIndex>1</SubIndex><BitLen>1</BitLen><Name>E-stop pressed</Name><DataType>BOOL</DataType></Entry>
          <Entry><Index>#x6000</Index><SubIndex>2</SubIndex><BitLen>1</BitLen><Name>Ink valve applied</Name><DataType>BOOL</DataType></Entry>
          <Entry><Index>#x0</Index><BitLen>6</BitLen></Entry>
        </TxPdo>
        <Eeprom><ByteSize>256</ByteSize><ConfigData>0501</ConfigData></Eeprom>
      </Device>
    </Devices>
  </Descriptions>
</EtherCATInfo>
