<?xml version="1.0" encoding="utf-8"?>
<!-- SPDX-License-Identifier: Apache-2.0 -->
<!-- The GenICam description of firmware_sim's simulated GigE Vision camera (served by
     firmware_sim/gige_camera.cc: GVCP by libaravis's ArvGvFakeCamera, GVSP by our sender).
     Registers below 0x1000 are the fake camera's core's (width, height, pixel format,
     offsets, exposure) and the bootstrap's; 0x1000-0x14FF are the simulated firmware's own.
     AcquisitionStart/Stop, TriggerMode and the frame period are ours on purpose: the core
     streams (badly timed) when its 0x124 is non-zero, and times frames by 0x138 / 0x300, so
     those stay out of the client's reach. Nothing lies at or above 0x10000, where the XML
     itself is mapped. docs/cameras.md lists the map. -->
<RegisterDescription
	ModelName="firmware_sim_CMV2000"
	VendorName="mocap"
	StandardNameSpace="None"
	SchemaMajorVersion="1"
	SchemaMinorVersion="0"
	SchemaSubMinorVersion="1"
	MajorVersion="1"
	MinorVersion="0"
	SubMinorVersion="0"
	ToolTip="firmware_sim simulated studio camera"
	ProductGuid="6d6f6361-7073-696d-0000-000000000001"
	VersionGuid="6d6f6361-7073-696d-0000-000000000100"
	xmlns="http://www.genicam.org/GenApi/Version_1_0"
	xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
	xsi:schemaLocation="http://www.genicam.org/GenApi/Version_1_0 GenApiSchema.xsd">

	<Category Name="Root" NameSpace="Standard">
		<pFeature>DeviceControl</pFeature>
		<pFeature>ImageFormatControl</pFeature>
		<pFeature>AcquisitionControl</pFeature>
		<pFeature>AnalogControl</pFeature>
		<pFeature>DigitalIOControl</pFeature>
		<pFeature>TransportLayerControl</pFeature>
		<pFeature>PtpControl</pFeature>
		<pFeature>Simulator</pFeature>
	</Category>

	<!-- ==================== Device control ==================== -->

	<Category Name="DeviceControl" NameSpace="Standard">
		<pFeature>DeviceVendorName</pFeature>
		<pFeature>DeviceModelName</pFeature>
		<pFeature>DeviceManufacturerInfo</pFeature>
		<pFeature>DeviceVersion</pFeature>
		<pFeature>DeviceFirmwareVersion</pFeature>
		<pFeature>DeviceSerialNumber</pFeature>
		<pFeature>DeviceID</pFeature>
		<pFeature>DeviceUserID</pFeature>
		<pFeature>DeviceTemperature</pFeature>
	</Category>

	<StringReg Name="DeviceVendorName" NameSpace="Standard">
		<Address>0x48</Address><Length>32</Length><AccessMode>RO</AccessMode><pPort>Device</pPort>
	</StringReg>
	<StringReg Name="DeviceModelName" NameSpace="Standard">
		<Address>0x68</Address><Length>32</Length><AccessMode>RO</AccessMode><pPort>Device</pPort>
	</StringReg>
	<StringReg Name="DeviceVersion" NameSpace="Standard">
		<Address>0x88</Address><Length>32</Length><AccessMode>RO</AccessMode><pPort>Device</pPort>
	</StringReg>
	<StringReg Name="DeviceManufacturerInfo" NameSpace="Standard">
		<Address>0xa8</Address><Length>48</Length><AccessMode>RO</AccessMode><pPort>Device</pPort>
	</StringReg>
	<StringReg Name="DeviceSerialNumber" NameSpace="Standard">
		<Address>0xd8</Address><Length>16</Length><AccessMode>RO</AccessMode><pPort>Device</pPort>
	</StringReg>
	<StringReg Name="DeviceID" NameSpace="Standard">
		<Address>0xd8</Address><Length>16</Length><AccessMode>RO</AccessMode><pPort>Device</pPort>
	</StringReg>
	<StringReg Name="DeviceUserID" NameSpace="Standard">
		<Address>0xe8</Address><Length>16</Length><AccessMode>RW</AccessMode><pPort>Device</pPort>
		<Cachable>NoCache</Cachable>
	</StringReg>
	<StringReg Name="DeviceFirmwareVersion" NameSpace="Standard">
		<Address>0x1400</Address><Length>32</Length><AccessMode>RO</AccessMode><pPort>Device</pPort>
	</StringReg>

	<Float Name="DeviceTemperature" NameSpace="Standard">
		<Description>Sensor board temperature (degrees Celsius).</Description>
		<pValue>DeviceTemperatureConverter</pValue>
		<Unit>C</Unit>
	</Float>
	<Converter Name="DeviceTemperatureConverter" NameSpace="Custom">
		<FormulaTo>FROM * 1000</FormulaTo>
		<FormulaFrom>TO / 1000</FormulaFrom>
		<pValue>DeviceTemperatureReg</pValue>
	</Converter>
	<IntReg Name="DeviceTemperatureReg" NameSpace="Custom">
		<Address>0x1020</Address><Length>4</Length><AccessMode>RO</AccessMode><pPort>Device</pPort>
		<Cachable>NoCache</Cachable><Sign>Signed</Sign><Endianess>BigEndian</Endianess>
	</IntReg>

	<!-- ==================== Image format control ==================== -->
	<!-- Width, Height, OffsetX and OffsetY are in output (binned) pixels. -->

	<Category Name="ImageFormatControl" NameSpace="Standard">
		<pFeature>SensorWidth</pFeature>
		<pFeature>SensorHeight</pFeature>
		<pFeature>WidthMax</pFeature>
		<pFeature>HeightMax</pFeature>
		<pFeature>Width</pFeature>
		<pFeature>Height</pFeature>
		<pFeature>OffsetX</pFeature>
		<pFeature>OffsetY</pFeature>
		<pFeature>BinningHorizontal</pFeature>
		<pFeature>BinningVertical</pFeature>
		<pFeature>PixelFormat</pFeature>
	</Category>

	<Integer Name="SensorWidth" NameSpace="Standard">
		<pValue>SensorWidthReg</pValue>
	</Integer>
	<IntReg Name="SensorWidthReg" NameSpace="Custom">
		<Address>0x11c</Address><Length>4</Length><AccessMode>RO</AccessMode><pPort>Device</pPort>
		<Sign>Unsigned</Sign><Endianess>BigEndian</Endianess>
	</IntReg>
	<Integer Name="SensorHeight" NameSpace="Standard">
		<pValue>SensorHeightReg</pValue>
	</Integer>
	<IntReg Name="SensorHeightReg" NameSpace="Custom">
		<Address>0x118</Address><Length>4</Length><AccessMode>RO</AccessMode><pPort>Device</pPort>
		<Sign>Unsigned</Sign><Endianess>BigEndian</Endianess>
	</IntReg>

	<IntSwissKnife Name="WidthMax" NameSpace="Standard">
		<pVariable Name="SW">SensorWidth</pVariable>
		<pVariable Name="BH">BinningHorizontal</pVariable>
		<Formula>SW / BH</Formula>
	</IntSwissKnife>
	<IntSwissKnife Name="HeightMax" NameSpace="Standard">
		<pVariable Name="SH">SensorHeight</pVariable>
		<pVariable Name="BV">BinningVertical</pVariable>
		<Formula>SH / BV</Formula>
	</IntSwissKnife>
	<IntSwissKnife Name="WidthLimit" NameSpace="Custom">
		<pVariable Name="WMAX">WidthMax</pVariable>
		<pVariable Name="OX">OffsetX</pVariable>
		<Formula>WMAX - OX</Formula>
	</IntSwissKnife>
	<IntSwissKnife Name="HeightLimit" NameSpace="Custom">
		<pVariable Name="HMAX">HeightMax</pVariable>
		<pVariable Name="OY">OffsetY</pVariable>
		<Formula>HMAX - OY</Formula>
	</IntSwissKnife>
	<IntSwissKnife Name="OffsetXLimit" NameSpace="Custom">
		<pVariable Name="WMAX">WidthMax</pVariable>
		<pVariable Name="W">Width</pVariable>
		<Formula>WMAX - W</Formula>
	</IntSwissKnife>
	<IntSwissKnife Name="OffsetYLimit" NameSpace="Custom">
		<pVariable Name="HMAX">HeightMax</pVariable>
		<pVariable Name="H">Height</pVariable>
		<Formula>HMAX - H</Formula>
	</IntSwissKnife>

	<Integer Name="Width" NameSpace="Standard">
		<pValue>WidthReg</pValue>
		<Min>16</Min>
		<pMax>WidthLimit</pMax>
		<Inc>16</Inc>
	</Integer>
	<IntReg Name="WidthReg" NameSpace="Custom">
		<Address>0x100</Address><Length>4</Length><AccessMode>RW</AccessMode><pPort>Device</pPort>
		<Sign>Unsigned</Sign><Endianess>BigEndian</Endianess>
	</IntReg>
	<Integer Name="Height" NameSpace="Standard">
		<pValue>HeightReg</pValue>
		<Min>2</Min>
		<pMax>HeightLimit</pMax>
		<Inc>2</Inc>
	</Integer>
	<IntReg Name="HeightReg" NameSpace="Custom">
		<Address>0x104</Address><Length>4</Length><AccessMode>RW</AccessMode><pPort>Device</pPort>
		<Sign>Unsigned</Sign><Endianess>BigEndian</Endianess>
	</IntReg>
	<Integer Name="OffsetX" NameSpace="Standard">
		<pValue>OffsetXReg</pValue>
		<Min>0</Min>
		<pMax>OffsetXLimit</pMax>
		<Inc>16</Inc>
	</Integer>
	<IntReg Name="OffsetXReg" NameSpace="Custom">
		<Address>0x130</Address><Length>4</Length><AccessMode>RW</AccessMode><pPort>Device</pPort>
		<Sign>Unsigned</Sign><Endianess>BigEndian</Endianess>
	</IntReg>
	<Integer Name="OffsetY" NameSpace="Standard">
		<pValue>OffsetYReg</pValue>
		<Min>0</Min>
		<pMax>OffsetYLimit</pMax>
		<Inc>2</Inc>
	</Integer>
	<IntReg Name="OffsetYReg" NameSpace="Custom">
		<Address>0x134</Address><Length>4</Length><AccessMode>RW</AccessMode><pPort>Device</pPort>
		<Sign>Unsigned</Sign><Endianess>BigEndian</Endianess>
	</IntReg>

	<Integer Name="BinningHorizontal" NameSpace="Standard">
		<Description>1, or 2: each output pixel is the mean of 2 sensor columns.</Description>
		<pValue>BinningHorizontalReg</pValue>
		<Min>1</Min><Max>2</Max><Inc>1</Inc>
	</Integer>
	<IntReg Name="BinningHorizontalReg" NameSpace="Custom">
		<Address>0x108</Address><Length>4</Length><AccessMode>RW</AccessMode><pPort>Device</pPort>
		<Sign>Unsigned</Sign><Endianess>BigEndian</Endianess>
	</IntReg>
	<Integer Name="BinningVertical" NameSpace="Standard">
		<Description>1, or 2: each output pixel is the mean of 2 sensor rows.</Description>
		<pValue>BinningVerticalReg</pValue>
		<Min>1</Min><Max>2</Max><Inc>1</Inc>
	</Integer>
	<IntReg Name="BinningVerticalReg" NameSpace="Custom">
		<Address>0x10c</Address><Length>4</Length><AccessMode>RW</AccessMode><pPort>Device</pPort>
		<Sign>Unsigned</Sign><Endianess>BigEndian</Endianess>
	</IntReg>

	<Enumeration Name="PixelFormat" NameSpace="Standard">
		<EnumEntry Name="Mono8" NameSpace="Standard"><Value>17301505</Value></EnumEntry>
		<EnumEntry Name="Mono10" NameSpace="Standard"><Value>17825795</Value></EnumEntry>
		<EnumEntry Name="Mono12" NameSpace="Standard"><Value>17825797</Value></EnumEntry>
		<EnumEntry Name="Mono16" NameSpace="Standard"><Value>17825799</Value></EnumEntry>
		<EnumEntry Name="Mono10p" NameSpace="Standard"><Value>17432646</Value></EnumEntry>
		<EnumEntry Name="Mono12p" NameSpace="Standard"><Value>17563719</Value></EnumEntry>
		<pValue>PixelFormatReg</pValue>
	</Enumeration>
	<IntReg Name="PixelFormatReg" NameSpace="Custom">
		<Address>0x128</Address><Length>4</Length><AccessMode>RW</AccessMode><pPort>Device</pPort>
		<Sign>Unsigned</Sign><Endianess>BigEndian</Endianess>
	</IntReg>

	<!-- ==================== Acquisition control ==================== -->

	<Category Name="AcquisitionControl" NameSpace="Standard">
		<pFeature>AcquisitionMode</pFeature>
		<pFeature>AcquisitionStart</pFeature>
		<pFeature>AcquisitionStop</pFeature>
		<pFeature>AcquisitionFrameRate</pFeature>
		<pFeature>TriggerSelector</pFeature>
		<pFeature>TriggerMode</pFeature>
		<pFeature>TriggerSource</pFeature>
		<pFeature>TriggerActivation</pFeature>
		<pFeature>TriggerSoftware</pFeature>
		<pFeature>ExposureTime</pFeature>
	</Category>

	<Enumeration Name="AcquisitionMode" NameSpace="Standard">
		<EnumEntry Name="Continuous" NameSpace="Standard"><Value>1</Value></EnumEntry>
		<pValue>AcquisitionModeReg</pValue>
	</Enumeration>
	<IntReg Name="AcquisitionModeReg" NameSpace="Custom">
		<Address>0x12c</Address><Length>4</Length><AccessMode>RW</AccessMode><pPort>Device</pPort>
		<Sign>Unsigned</Sign><Endianess>BigEndian</Endianess>
	</IntReg>

	<Command Name="AcquisitionStart" NameSpace="Standard">
		<pValue>AcquisitionCommandReg</pValue>
		<CommandValue>1</CommandValue>
	</Command>
	<Command Name="AcquisitionStop" NameSpace="Standard">
		<pValue>AcquisitionCommandReg</pValue>
		<CommandValue>0</CommandValue>
	</Command>
	<IntReg Name="AcquisitionCommandReg" NameSpace="Custom">
		<Address>0x1030</Address><Length>4</Length><AccessMode>WO</AccessMode><pPort>Device</pPort>
		<Sign>Unsigned</Sign><Endianess>BigEndian</Endianess>
	</IntReg>

	<Float Name="AcquisitionFrameRate" NameSpace="Standard">
		<Description>Free-run frame rate (Hz); the period is kept as whole microseconds.</Description>
		<pValue>AcquisitionFrameRateConverter</pValue>
		<Min>1</Min><Max>1000</Max><Unit>Hz</Unit>
	</Float>
	<Converter Name="AcquisitionFrameRateConverter" NameSpace="Custom">
		<FormulaTo>1000000 / FROM</FormulaTo>
		<FormulaFrom>1000000 / TO</FormulaFrom>
		<pValue>AcquisitionFramePeriodReg</pValue>
	</Converter>
	<IntReg Name="AcquisitionFramePeriodReg" NameSpace="Custom">
		<Address>0x1038</Address><Length>4</Length><AccessMode>RW</AccessMode><pPort>Device</pPort>
		<Sign>Unsigned</Sign><Endianess>BigEndian</Endianess>
	</IntReg>

	<Enumeration Name="TriggerSelector" NameSpace="Standard">
		<EnumEntry Name="FrameStart" NameSpace="Standard"><Value>0</Value></EnumEntry>
		<pValue>TriggerSelectorReg</pValue>
	</Enumeration>
	<IntReg Name="TriggerSelectorReg" NameSpace="Custom">
		<Address>0x1040</Address><Length>4</Length><AccessMode>RW</AccessMode><pPort>Device</pPort>
		<Sign>Unsigned</Sign><Endianess>BigEndian</Endianess>
	</IntReg>

	<Enumeration Name="TriggerMode" NameSpace="Standard">
		<EnumEntry Name="Off" NameSpace="Standard"><Value>0</Value></EnumEntry>
		<EnumEntry Name="On" NameSpace="Standard"><Value>1</Value></EnumEntry>
		<pValue>TriggerModeReg</pValue>
	</Enumeration>
	<IntReg Name="TriggerModeReg" NameSpace="Custom">
		<Address>0x1034</Address><Length>4</Length><AccessMode>RW</AccessMode><pPort>Device</pPort>
		<Sign>Unsigned</Sign><Endianess>BigEndian</Endianess>
	</IntReg>

	<Enumeration Name="TriggerSource" NameSpace="Standard">
		<EnumEntry Name="Software" NameSpace="Standard"><Value>0</Value></EnumEntry>
		<EnumEntry Name="Line0" NameSpace="Standard"><Value>1</Value></EnumEntry>
		<pValue>TriggerSourceReg</pValue>
	</Enumeration>
	<IntReg Name="TriggerSourceReg" NameSpace="Custom">
		<Address>0x1044</Address><Length>4</Length><AccessMode>RW</AccessMode><pPort>Device</pPort>
		<Sign>Unsigned</Sign><Endianess>BigEndian</Endianess>
	</IntReg>

	<Enumeration Name="TriggerActivation" NameSpace="Standard">
		<EnumEntry Name="RisingEdge" NameSpace="Standard"><Value>0</Value></EnumEntry>
		<EnumEntry Name="FallingEdge" NameSpace="Standard"><Value>1</Value></EnumEntry>
		<pValue>TriggerActivationReg</pValue>
	</Enumeration>
	<IntReg Name="TriggerActivationReg" NameSpace="Custom">
		<Address>0x308</Address><Length>4</Length><AccessMode>RW</AccessMode><pPort>Device</pPort>
		<Sign>Unsigned</Sign><Endianess>BigEndian</Endianess>
	</IntReg>

	<Command Name="TriggerSoftware" NameSpace="Standard">
		<pValue>TriggerSoftwareReg</pValue>
		<CommandValue>1</CommandValue>
	</Command>
	<IntReg Name="TriggerSoftwareReg" NameSpace="Custom">
		<Address>0x1048</Address><Length>4</Length><AccessMode>WO</AccessMode><pPort>Device</pPort>
		<Sign>Unsigned</Sign><Endianess>BigEndian</Endianess>
	</IntReg>

	<Float Name="ExposureTime" NameSpace="Standard">
		<Description>Exposure (strobe flash) duration in whole microseconds.</Description>
		<pValue>ExposureTimeConverter</pValue>
		<Min>10</Min><Max>100000</Max><Unit>us</Unit>
	</Float>
	<Converter Name="ExposureTimeConverter" NameSpace="Custom">
		<FormulaTo>FROM</FormulaTo>
		<FormulaFrom>TO</FormulaFrom>
		<pValue>ExposureTimeReg</pValue>
	</Converter>
	<IntReg Name="ExposureTimeReg" NameSpace="Custom">
		<Address>0x120</Address><Length>4</Length><AccessMode>RW</AccessMode><pPort>Device</pPort>
		<Sign>Unsigned</Sign><Endianess>BigEndian</Endianess>
	</IntReg>

	<!-- ==================== Analog control ==================== -->

	<Category Name="AnalogControl" NameSpace="Standard">
		<pFeature>Gain</pFeature>
	</Category>

	<Float Name="Gain" NameSpace="Standard">
		<Description>Analog gain (dB), kept in hundredths of a dB.</Description>
		<pValue>GainConverter</pValue>
		<Min>0</Min><Max>24</Max><Unit>dB</Unit>
	</Float>
	<Converter Name="GainConverter" NameSpace="Custom">
		<FormulaTo>FROM * 100</FormulaTo>
		<FormulaFrom>TO / 100</FormulaFrom>
		<pValue>GainReg</pValue>
	</Converter>
	<IntReg Name="GainReg" NameSpace="Custom">
		<Address>0x1010</Address><Length>4</Length><AccessMode>RW</AccessMode><pPort>Device</pPort>
		<Sign>Unsigned</Sign><Endianess>BigEndian</Endianess>
	</IntReg>

	<!-- ==================== Digital I/O ==================== -->
	<!-- Line0: opto-isolated trigger input. Line1: strobe output to the IR ring.
	     Line2: general purpose. Registers per line, 4 bytes apart. -->

	<Category Name="DigitalIOControl" NameSpace="Standard">
		<pFeature>LineSelector</pFeature>
		<pFeature>LineMode</pFeature>
		<pFeature>LineSource</pFeature>
		<pFeature>LineInverter</pFeature>
	</Category>

	<Enumeration Name="LineSelector" NameSpace="Standard">
		<EnumEntry Name="Line0" NameSpace="Standard"><Value>0</Value></EnumEntry>
		<EnumEntry Name="Line1" NameSpace="Standard"><Value>1</Value></EnumEntry>
		<EnumEntry Name="Line2" NameSpace="Standard"><Value>2</Value></EnumEntry>
		<pValue>LineSelectorReg</pValue>
	</Enumeration>
	<IntReg Name="LineSelectorReg" NameSpace="Custom">
		<Address>0x1050</Address><Length>4</Length><AccessMode>RW</AccessMode><pPort>Device</pPort>
		<Sign>Unsigned</Sign><Endianess>BigEndian</Endianess>
	</IntReg>

	<Enumeration Name="LineMode" NameSpace="Standard">
		<EnumEntry Name="Input" NameSpace="Standard"><Value>0</Value></EnumEntry>
		<EnumEntry Name="Output" NameSpace="Standard"><Value>1</Value></EnumEntry>
		<pValue>LineModeReg</pValue>
	</Enumeration>
	<IntReg Name="LineModeReg" NameSpace="Custom">
		<Address>0x1060</Address>
		<pIndex Offset="4">LineSelectorReg</pIndex>
		<Length>4</Length><AccessMode>RW</AccessMode><pPort>Device</pPort>
		<Cachable>NoCache</Cachable><Sign>Unsigned</Sign><Endianess>BigEndian</Endianess>
	</IntReg>

	<Enumeration Name="LineSource" NameSpace="Standard">
		<EnumEntry Name="Off" NameSpace="Standard"><Value>0</Value></EnumEntry>
		<EnumEntry Name="ExposureActive" NameSpace="Standard"><Value>1</Value></EnumEntry>
		<pValue>LineSourceReg</pValue>
	</Enumeration>
	<IntReg Name="LineSourceReg" NameSpace="Custom">
		<Address>0x1070</Address>
		<pIndex Offset="4">LineSelectorReg</pIndex>
		<Length>4</Length><AccessMode>RW</AccessMode><pPort>Device</pPort>
		<Cachable>NoCache</Cachable><Sign>Unsigned</Sign><Endianess>BigEndian</Endianess>
	</IntReg>

	<Boolean Name="LineInverter" NameSpace="Standard">
		<pValue>LineInverterReg</pValue>
		<OnValue>1</OnValue><OffValue>0</OffValue>
	</Boolean>
	<IntReg Name="LineInverterReg" NameSpace="Custom">
		<Address>0x1080</Address>
		<pIndex Offset="4">LineSelectorReg</pIndex>
		<Length>4</Length><AccessMode>RW</AccessMode><pPort>Device</pPort>
		<Cachable>NoCache</Cachable><Sign>Unsigned</Sign><Endianess>BigEndian</Endianess>
	</IntReg>

	<!-- ==================== Transport layer ==================== -->
	<!-- GevSCPSPacketSize (0xd04) and GevSCPD (0xd08, ns) are the ones Aravis's ArvGvDevice
	     adds to every description that lacks them; the sender honours both per frame. -->

	<Category Name="TransportLayerControl" NameSpace="Standard">
		<pFeature>PayloadSize</pFeature>
		<pFeature>GevTimestampTickFrequency</pFeature>
		<pFeature>GevHeartbeatTimeout</pFeature>
	</Category>

	<IntSwissKnife Name="PayloadSize" NameSpace="Standard">
		<pVariable Name="W">Width</pVariable>
		<pVariable Name="H">Height</pVariable>
		<pVariable Name="PF">PixelFormat</pVariable>
		<Formula>W * H * ((PF &gt;&gt; 16) &amp; 0xFF) / 8</Formula>
	</IntSwissKnife>

	<Integer Name="GevTimestampTickFrequency" NameSpace="Standard">
		<pValue>GevTimestampTickFrequencyReg</pValue>
	</Integer>
	<IntReg Name="GevTimestampTickFrequencyReg" NameSpace="Custom">
		<Address>0x93c</Address><Length>8</Length><AccessMode>RO</AccessMode><pPort>Device</pPort>
		<Sign>Unsigned</Sign><Endianess>BigEndian</Endianess>
	</IntReg>

	<Integer Name="GevHeartbeatTimeout" NameSpace="Standard">
		<pValue>GevHeartbeatTimeoutReg</pValue>
		<Min>500</Min><Max>60000</Max><Unit>ms</Unit>
	</Integer>
	<IntReg Name="GevHeartbeatTimeoutReg" NameSpace="Custom">
		<Address>0x938</Address><Length>4</Length><AccessMode>RW</AccessMode><pPort>Device</pPort>
		<Sign>Unsigned</Sign><Endianess>BigEndian</Endianess>
	</IntReg>

	<!-- ==================== PTP (IEEE 1588) ==================== -->
	<!-- PtpStatus and PtpOffsetFromMaster are refreshed by the firmware continuously (at least
	     every 5 ms); PtpDataSetLatch is accepted (the values are always current). The
	     GevIEEE1588 names of older GigE Vision cameras alias the same registers. -->

	<Category Name="PtpControl" NameSpace="Standard">
		<pFeature>PtpEnable</pFeature>
		<pFeature>PtpStatus</pFeature>
		<pFeature>PtpDataSetLatch</pFeature>
		<pFeature>PtpOffsetFromMaster</pFeature>
	</Category>

	<Boolean Name="PtpEnable" NameSpace="Standard">
		<pValue>PtpEnableReg</pValue>
		<OnValue>1</OnValue><OffValue>0</OffValue>
	</Boolean>
	<Boolean Name="GevIEEE1588" NameSpace="Standard">
		<pValue>PtpEnableReg</pValue>
		<OnValue>1</OnValue><OffValue>0</OffValue>
	</Boolean>
	<IntReg Name="PtpEnableReg" NameSpace="Custom">
		<Address>0x1100</Address><Length>4</Length><AccessMode>RW</AccessMode><pPort>Device</pPort>
		<Cachable>NoCache</Cachable><Sign>Unsigned</Sign><Endianess>BigEndian</Endianess>
	</IntReg>

	<Enumeration Name="PtpStatus" NameSpace="Standard">
		<EnumEntry Name="Initializing" NameSpace="Standard"><Value>1</Value></EnumEntry>
		<EnumEntry Name="Faulty" NameSpace="Standard"><Value>2</Value></EnumEntry>
		<EnumEntry Name="Disabled" NameSpace="Standard"><Value>3</Value></EnumEntry>
		<EnumEntry Name="Listening" NameSpace="Standard"><Value>4</Value></EnumEntry>
		<EnumEntry Name="PreMaster" NameSpace="Standard"><Value>5</Value></EnumEntry>
		<EnumEntry Name="Master" NameSpace="Standard"><Value>6</Value></EnumEntry>
		<EnumEntry Name="Passive" NameSpace="Standard"><Value>7</Value></EnumEntry>
		<EnumEntry Name="Uncalibrated" NameSpace="Standard"><Value>8</Value></EnumEntry>
		<EnumEntry Name="Slave" NameSpace="Standard"><Value>9</Value></EnumEntry>
		<pValue>PtpStatusReg</pValue>
	</Enumeration>
	<Enumeration Name="GevIEEE1588Status" NameSpace="Standard">
		<EnumEntry Name="Initializing" NameSpace="Standard"><Value>1</Value></EnumEntry>
		<EnumEntry Name="Faulty" NameSpace="Standard"><Value>2</Value></EnumEntry>
		<EnumEntry Name="Disabled" NameSpace="Standard"><Value>3</Value></EnumEntry>
		<EnumEntry Name="Listening" NameSpace="Standard"><Value>4</Value></EnumEntry>
		<EnumEntry Name="PreMaster" NameSpace="Standard"><Value>5</Value></EnumEntry>
		<EnumEntry Name="Master" NameSpace="Standard"><Value>6</Value></EnumEntry>
		<EnumEntry Name="Passive" NameSpace="Standard"><Value>7</Value></EnumEntry>
		<EnumEntry Name="Uncalibrated" NameSpace="Standard"><Value>8</Value></EnumEntry>
		<EnumEntry Name="Slave" NameSpace="Standard"><Value>9</Value></EnumEntry>
		<pValue>PtpStatusReg</pValue>
	</Enumeration>
	<IntReg Name="PtpStatusReg" NameSpace="Custom">
		<Address>0x1104</Address><Length>4</Length><AccessMode>RO</AccessMode><pPort>Device</pPort>
		<Cachable>NoCache</Cachable><Sign>Unsigned</Sign><Endianess>BigEndian</Endianess>
	</IntReg>

	<Command Name="PtpDataSetLatch" NameSpace="Standard">
		<pValue>PtpDataSetLatchReg</pValue>
		<CommandValue>1</CommandValue>
	</Command>
	<Command Name="GevIEEE1588DataSetLatch" NameSpace="Standard">
		<pValue>PtpDataSetLatchReg</pValue>
		<CommandValue>1</CommandValue>
	</Command>
	<IntReg Name="PtpDataSetLatchReg" NameSpace="Custom">
		<Address>0x1108</Address><Length>4</Length><AccessMode>WO</AccessMode><pPort>Device</pPort>
		<Sign>Unsigned</Sign><Endianess>BigEndian</Endianess>
	</IntReg>

	<Integer Name="PtpOffsetFromMaster" NameSpace="Standard">
		<pValue>PtpOffsetFromMasterReg</pValue>
		<Unit>ns</Unit>
	</Integer>
	<Integer Name="GevIEEE1588OffsetFromMaster" NameSpace="Standard">
		<pValue>PtpOffsetFromMasterReg</pValue>
		<Unit>ns</Unit>
	</Integer>
	<IntReg Name="PtpOffsetFromMasterReg" NameSpace="Custom">
		<Address>0x1110</Address><Length>8</Length><AccessMode>RO</AccessMode><pPort>Device</pPort>
		<Cachable>NoCache</Cachable><Sign>Signed</Sign><Endianess>BigEndian</Endianess>
	</IntReg>

	<!-- ==================== Simulator ==================== -->

	<Category Name="Simulator" NameSpace="Custom">
		<pFeature>SimTestPattern</pFeature>
		<pFeature>SimPtpNoMaster</pFeature>
		<pFeature>SimFrameCount</pFeature>
		<pFeature>SimWorldFrame</pFeature>
		<pFeature>SimTriggerOverlapCount</pFeature>
		<pFeature>SimFramesSkipped</pFeature>
	</Category>

	<Integer Name="SimTestPattern" NameSpace="Custom">
		<Description>0: the rendered scene. 1: a ramp, pixel (x + 3 y + frame count) modulo 2^bits.</Description>
		<pValue>SimTestPatternReg</pValue>
		<Min>0</Min><Max>1</Max>
	</Integer>
	<IntReg Name="SimTestPatternReg" NameSpace="Custom">
		<Address>0x1200</Address><Length>4</Length><AccessMode>RW</AccessMode><pPort>Device</pPort>
		<Cachable>NoCache</Cachable><Sign>Unsigned</Sign><Endianess>BigEndian</Endianess>
	</IntReg>

	<Boolean Name="SimPtpNoMaster" NameSpace="Custom">
		<Description>Fault: no PTP master answers this camera, which stays Listening.</Description>
		<pValue>SimPtpNoMasterReg</pValue>
		<OnValue>1</OnValue><OffValue>0</OffValue>
	</Boolean>
	<IntReg Name="SimPtpNoMasterReg" NameSpace="Custom">
		<Address>0x1204</Address><Length>4</Length><AccessMode>RW</AccessMode><pPort>Device</pPort>
		<Cachable>NoCache</Cachable><Sign>Unsigned</Sign><Endianess>BigEndian</Endianess>
	</IntReg>

	<Integer Name="SimFrameCount" NameSpace="Custom">
		<Description>Frames of the current acquisition sent so far.</Description>
		<pValue>SimFrameCountReg</pValue>
	</Integer>
	<IntReg Name="SimFrameCountReg" NameSpace="Custom">
		<Address>0x1208</Address><Length>4</Length><AccessMode>RO</AccessMode><pPort>Device</pPort>
		<Cachable>NoCache</Cachable><Sign>Unsigned</Sign><Endianess>BigEndian</Endianess>
	</IntReg>

	<Integer Name="SimWorldFrame" NameSpace="Custom">
		<Description>The world frame the last frame sent shows.</Description>
		<pValue>SimWorldFrameReg</pValue>
	</Integer>
	<IntReg Name="SimWorldFrameReg" NameSpace="Custom">
		<Address>0x120c</Address><Length>4</Length><AccessMode>RO</AccessMode><pPort>Device</pPort>
		<Cachable>NoCache</Cachable><Sign>Unsigned</Sign><Endianess>BigEndian</Endianess>
	</IntReg>

	<Integer Name="SimTriggerOverlapCount" NameSpace="Custom">
		<Description>Triggers of the current acquisition lost because the previous frame was still being produced.</Description>
		<pValue>SimTriggerOverlapCountReg</pValue>
	</Integer>
	<IntReg Name="SimTriggerOverlapCountReg" NameSpace="Custom">
		<Address>0x1210</Address><Length>4</Length><AccessMode>RO</AccessMode><pPort>Device</pPort>
		<Cachable>NoCache</Cachable><Sign>Unsigned</Sign><Endianess>BigEndian</Endianess>
	</IntReg>

	<Integer Name="SimFramesSkipped" NameSpace="Custom">
		<Description>Free-run frames of the current acquisition not read out in time (their block ids are skipped).</Description>
		<pValue>SimFramesSkippedReg</pValue>
	</Integer>
	<IntReg Name="SimFramesSkippedReg" NameSpace="Custom">
		<Address>0x1214</Address><Length>4</Length><AccessMode>RO</AccessMode><pPort>Device</pPort>
		<Cachable>NoCache</Cachable><Sign>Unsigned</Sign><Endianess>BigEndian</Endianess>
	</IntReg>

	<Port Name="Device" NameSpace="Standard"/>

</RegisterDescription>
